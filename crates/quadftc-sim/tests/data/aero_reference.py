"""Independent reference for quadftc-sim's aero.rs: RotorPy's aerodynamic
wrench (parasitic drag, rotor drag / induced inflow, blade flapping) written
again in NumPy from its published equations, evaluated on seeded random
states of the S500 and written to aero_reference.csv. Run once:
python3 aero_reference.py > aero_reference.csv

Frames as in quadftc: body x forward, y left, z up, "+" layout, rotor i at
arm angle (i - 1) * 90 degrees. Flapping with quadftc's sign (nose up in
forward flight): M_i = k_flap * Omega_i * (v_i x e_z).
"""
import math

import numpy as np

RPM = math.pi / 30.0
ARM_M = 0.243
C_D = np.array([0.011, 0.011, 0.022])
K_D, K_Z, K_FLAP = 5.7e-4, 5.7e-4, 3.0e-6

rotors = np.array([[ARM_M * math.cos(a), ARM_M * math.sin(a), 0.0] for a in np.arange(4) * math.pi / 2])
rotors[np.abs(rotors) < 1e-15] = 0.0


def hat(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def wrench(airspeed_body, rates_body, speeds_radps):
    local = airspeed_body[:, None] + hat(rates_body) @ rotors.T
    drag = -np.linalg.norm(airspeed_body) * C_D * airspeed_body
    h_force = -speeds_radps * (np.diag([K_D, K_D, K_Z]) @ local)
    flap = K_FLAP * speeds_radps * np.array([np.cross(local[:, i], [0.0, 0.0, 1.0]) for i in range(4)]).T
    moment = sum(np.cross(rotors[i], h_force[:, i]) for i in range(4)) + flap.sum(axis=1)
    return drag + h_force.sum(axis=1), moment


rng = np.random.default_rng(13)
print("vbx,vby,vbz,p,q,r,w1_rpm,w2_rpm,w3_rpm,w4_rpm,fx,fy,fz,mx,my,mz")
for _ in range(64):
    v = rng.uniform(-8.0, 8.0, 3)
    w = rng.uniform(-3.0, 3.0, 3)
    rpm = rng.uniform(1500.0, 4500.0, 4)
    f, m = wrench(v, w, rpm * RPM)
    print(",".join(repr(float(x)) for x in [*v, *w, *rpm, *f, *m]))
