//! A campaign in the playground: the axes over the scenario being edited,
//! expanded and aggregated by quadftc-campaign exactly as `quadftc sweep`
//! does. Two halves, for the two sides of the page: [`CampaignPlan`] in each
//! campaign worker runs cases to their CSV rows; [`CampaignView`] on the
//! page collects the rows (in whatever order the workers finish them), keeps
//! the aggregate, draws the heat map and histograms
//! (`campaign_charts.rs`), and writes the case table, byte for byte the
//! CLI's `cases.csv`.

use std::collections::BTreeMap;

use quadftc_campaign::aggregate::Aggregate;
use quadftc_campaign::campaign::{Campaign, CampaignFile};
use quadftc_campaign::figures::{HEAT_MAP_FIGURES, HeatMap};
use quadftc_campaign::row::{self, Cell, ColumnSpec};
use quadftc_campaign::{CampaignError, link, run_summary};
use quadftc_sim::Scenario;
use serde::Serialize;
use wasm_bindgen::prelude::*;
use web_sys::HtmlCanvasElement;

use crate::campaign_charts;
use crate::scenario_tools::{scenario_from_js, to_js};

/// Most cases the page runs: a browser tab holds every row (some 1 kB of
/// text and cells each) and a 20 s case takes some 30 ms of one worker, so
/// 20,000 cases are about 20 MB and, on four workers, two and a half
/// minutes. A larger question is `quadftc sweep`'s.
pub const MAX_PAGE_CASES: u64 = 20_000;

fn campaign_error(error: CampaignError) -> JsValue {
    js_sys::Error::new(&error.to_string()).into()
}

/// The campaign of a campaign file as JSON text (the TOML's shape) over
/// `base`, with its columns. JSON text, not an object: a whole number stays
/// one (`1`, not `1.0`), as the TOML file writes it.
fn campaign_of(file: &str, base: JsValue) -> Result<(Campaign, Vec<ColumnSpec>), JsValue> {
    let base: Scenario = scenario_from_js(base)?;
    let file = CampaignFile::from_json_str(file).map_err(campaign_error)?;
    let campaign = Campaign::new(file, &base).map_err(campaign_error)?;
    if campaign.case_count() > MAX_PAGE_CASES {
        return Err(js_sys::Error::new(&format!(
            "axes: {} cases are more than the page runs ({MAX_PAGE_CASES}); run it with `quadftc sweep`",
            campaign.case_count()
        ))
        .into());
    }
    let columns = row::columns(&campaign).map_err(campaign_error)?;
    Ok((campaign, columns))
}

/// A campaign as a campaign worker holds it: runs one case at a time.
#[wasm_bindgen]
pub struct CampaignPlan {
    campaign: Campaign,
    columns: Vec<ColumnSpec>,
}

#[wasm_bindgen]
impl CampaignPlan {
    /// The campaign `file` (JSON text of the campaign TOML's shape) over
    /// the scenario object `base`; refused with the field's path
    /// (`axes[0].range.step: ...`).
    #[wasm_bindgen(constructor)]
    pub fn new(file: &str, base: JsValue) -> Result<CampaignPlan, JsValue> {
        let (campaign, columns) = campaign_of(file, base)?;
        Ok(CampaignPlan { campaign, columns })
    }

    /// Runs case `k` and returns its row as one CSV line (with its newline),
    /// the line `quadftc sweep` writes for it.
    pub fn run_case(&self, k: f64) -> Result<String, JsValue> {
        let k = k as u64;
        let scenario = self.campaign.case(k).map_err(campaign_error)?;
        let summary = run_summary(scenario.clone())
            .map_err(|e| campaign_error(CampaignError::Case { case: k, message: e.to_string() }))?;
        let cells = row::row(&self.campaign, &self.columns, k, &scenario, &summary).map_err(campaign_error)?;
        Ok(row::csv_line(&cells))
    }

    /// Plant steps case `k` integrates (its duration over the plant step):
    /// what the worker's speed is counted in.
    pub fn plant_steps(&self, k: f64) -> Result<f64, JsValue> {
        let scenario = self.campaign.case(k as u64).map_err(campaign_error)?;
        Ok(scenario.control_steps() as f64 * scenario.plant_steps_per_control_period() as f64)
    }
}

/// A campaign as the page shows it, filled in as the rows arrive.
#[wasm_bindgen]
pub struct CampaignView {
    campaign: Campaign,
    base: Scenario,
    columns: Vec<ColumnSpec>,
    aggregate: Aggregate,
    /// The rows received, by case id, as the CSV lines they came as.
    lines: BTreeMap<u64, String>,
}

/// What the page is told of a campaign it set up.
#[derive(Serialize)]
struct Outline {
    cases: u64,
    axes: Vec<String>,
}

#[wasm_bindgen]
impl CampaignView {
    /// As [`CampaignPlan::new`].
    #[wasm_bindgen(constructor)]
    pub fn new(file: &str, base: JsValue) -> Result<CampaignView, JsValue> {
        let base_scenario = scenario_from_js(base.clone())?;
        let (campaign, columns) = campaign_of(file, base)?;
        let aggregate = Aggregate::new(&campaign, &columns);
        Ok(CampaignView { campaign, base: base_scenario, columns, aggregate, lines: BTreeMap::new() })
    }

    /// `{ cases, axes }`: the case count and the axes' paths.
    #[wasm_bindgen(unchecked_return_type = "{ cases: number, axes: string[] }")]
    pub fn outline(&self) -> Result<JsValue, JsValue> {
        to_js(&Outline {
            cases: self.campaign.case_count(),
            axes: self.campaign.axes().iter().map(|a| a.path().to_string()).collect(),
        })
    }

    /// Cases in the campaign.
    pub fn case_count(&self) -> f64 {
        self.campaign.case_count() as f64
    }

    /// Cases whose row has arrived.
    pub fn done(&self) -> f64 {
        self.lines.len() as f64
    }

    /// Takes case `k`'s row, the line a worker's `run_case` returned.
    pub fn push_row(&mut self, k: f64, line: &str) -> Result<(), JsValue> {
        let k = k as u64;
        let texts = row::split_csv_line(line.trim_end_matches('\n'));
        if texts.len() != self.columns.len() || texts.first().map(String::as_str) != Some(k.to_string().as_str()) {
            return Err(js_sys::Error::new(&format!("case {k}: the row does not fit the campaign's columns")).into());
        }
        let cells = texts
            .iter()
            .zip(&self.columns)
            .map(|(text, column)| Cell::parse(text, column.kind))
            .collect::<Option<Vec<Cell>>>()
            .ok_or_else(|| js_sys::Error::new(&format!("case {k}: a cell is not of its column's type")))?;
        if self.lines.insert(k, line.to_string()).is_none() {
            self.aggregate.push(&cells);
        }
        Ok(())
    }

    /// The case table so far: the header and the rows in case order; once
    /// every case is in, byte for byte `quadftc sweep`'s `cases.csv`.
    pub fn cases_csv(&self) -> String {
        let mut text = row::csv_header(&self.columns);
        for line in self.lines.values() {
            text.push_str(line);
        }
        text
    }

    /// The aggregate so far, as `quadftc sweep`'s `aggregate.csv`.
    pub fn aggregate_csv(&self) -> String {
        self.aggregate.csv()
    }

    /// Case `k` as a scenario object, to fly as a normal run.
    pub fn case_scenario(&self, k: f64) -> Result<JsValue, JsValue> {
        to_js(&self.campaign.case(k as u64).map_err(campaign_error)?)
    }

    /// The campaign file as JSON text, as the constructor takes it.
    pub fn campaign_json(&self) -> Result<String, JsValue> {
        serde_json::to_string(self.campaign.file()).map_err(|e| js_sys::Error::new(&e.to_string()).into())
    }

    /// The campaign file as TOML, its base the scenario file `base_file`
    /// (saved beside it): `quadftc sweep` runs the same cases from the two.
    pub fn campaign_toml(&self, base_file: &str) -> Result<String, JsValue> {
        let mut file = self.campaign.file().clone();
        file.base = quadftc_campaign::campaign::BaseScenario::File(base_file.to_string());
        file.to_toml_string().map_err(campaign_error)
    }

    /// The campaign's playground link on `url_base` (`#c1....`).
    pub fn link(&self, url_base: &str) -> Result<String, JsValue> {
        link::link(url_base, self.campaign.file(), &self.base).map_err(campaign_error)
    }

    /// The figures a heat map can show (aggregate column names).
    pub fn heat_map_figures() -> Vec<String> {
        HEAT_MAP_FIGURES.iter().map(|f| f.to_string()).collect()
    }

    /// Draws the heat map of `figure` on `canvas` at the page's `scale`.
    pub fn draw_heat_map(&self, canvas: HtmlCanvasElement, figure: &str, scale: f64) -> Result<(), JsValue> {
        campaign_charts::draw_heat_map(canvas, HeatMap::of(&self.aggregate, figure).as_ref(), figure, scale)
    }

    /// The case a click at (`x`, `y`) device pixels on a heat map canvas of
    /// `width` × `height` opens: the first case of the cell there.
    pub fn heat_map_case_at(&self, width: f64, height: f64, x: f64, y: f64, scale: f64) -> Option<f64> {
        let heat = HeatMap::of(&self.aggregate, HEAT_MAP_FIGURES[0])?;
        campaign_charts::heat_map_cell_at(&heat, (width, height), (x, y), scale).map(|c| c.first_case as f64)
    }

    /// Draws histogram `index` (0 loss error, 1 detection delay, 2
    /// touchdown speed) on `canvas`: of the whole campaign, or with `axis`
    /// (an index of the outline's axes) one per value of that axis.
    pub fn draw_histogram(
        &self,
        canvas: HtmlCanvasElement,
        index: usize,
        axis: Option<usize>,
        scale: f64,
    ) -> Result<(), JsValue> {
        match axis {
            None => campaign_charts::draw_histogram(canvas, &self.aggregate.all, index, scale),
            Some(axis) => campaign_charts::draw_axis_histograms(canvas, &self.aggregate, index, axis, scale),
        }
    }
}

/// The campaign of a campaign link: `{ campaignJson, base }` (the campaign
/// file as JSON text and the base scenario object), or an error saying what
/// is wrong.
#[wasm_bindgen(unchecked_return_type = "{ campaignJson: string, base: import('../protocol.js').Scenario }")]
pub fn decode_campaign_link(text: &str) -> Result<JsValue, JsValue> {
    #[derive(Serialize)]
    #[serde(rename_all = "camelCase")]
    struct Decoded {
        campaign_json: String,
        base: Scenario,
    }
    let (campaign, base) = link::decode(text).map_err(campaign_error)?;
    let campaign_json = serde_json::to_string(&campaign).map_err(|e| js_sys::Error::new(&e.to_string()))?;
    to_js(&Decoded { campaign_json, base })
}

/// Whether `text` (an address or its fragment) holds a campaign link.
#[wasm_bindgen]
pub fn is_campaign_link(text: &str) -> bool {
    link::is_campaign_link(text)
}
