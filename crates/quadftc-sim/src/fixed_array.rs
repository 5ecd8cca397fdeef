//! Serde readers for the scenario's fixed-length number arrays that refuse
//! extra elements. The TOML reader hands a `[f64; 3]` a longer array and
//! silently drops the rest (`position_m = [0, 0, 10, 99, "junk"]`); JSON
//! refuses it. With these, both refuse it, naming the field.

use core::fmt;
use core::marker::PhantomData;

use serde::Deserializer;
use serde::de::{Error, IgnoredAny, SeqAccess, Visitor};

struct Exact<const N: usize>;

impl<'de, const N: usize> Visitor<'de> for Exact<N> {
    type Value = [f64; N];

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "an array of {N} numbers")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[f64; N], A::Error> {
        let mut values = [0.0; N];
        for (i, slot) in values.iter_mut().enumerate() {
            *slot = seq.next_element()?.ok_or_else(|| A::Error::invalid_length(i, &self))?;
        }
        let mut extra = 0;
        while seq.next_element::<IgnoredAny>()?.is_some() {
            extra += 1;
        }
        if extra > 0 {
            return Err(A::Error::invalid_length(N + extra, &self));
        }
        Ok(values)
    }
}

/// Reads exactly `N` numbers.
pub fn deserialize<'de, D: Deserializer<'de>, const N: usize>(deserializer: D) -> Result<[f64; N], D::Error> {
    deserializer.deserialize_seq(Exact::<N>)
}

struct ExactOption<const N: usize>(PhantomData<[f64; N]>);

impl<'de, const N: usize> Visitor<'de> for ExactOption<N> {
    type Value = Option<[f64; N]>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "an array of {N} numbers or nothing")
    }

    fn visit_none<E: Error>(self) -> Result<Self::Value, E> {
        Ok(None)
    }

    fn visit_unit<E: Error>(self) -> Result<Self::Value, E> {
        Ok(None)
    }

    fn visit_some<D: Deserializer<'de>>(self, deserializer: D) -> Result<Self::Value, D::Error> {
        deserialize(deserializer).map(Some)
    }
}

/// Reads exactly `N` numbers, or nothing (`null`).
pub fn option<'de, D: Deserializer<'de>, const N: usize>(deserializer: D) -> Result<Option<[f64; N]>, D::Error> {
    deserializer.deserialize_option(ExactOption::<N>(PhantomData))
}
