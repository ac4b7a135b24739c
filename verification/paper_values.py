"""Numbers reported by Taherzadeh, Picioreanu & Horn (2012), Biophys. J. 102:1483–1492.

Published facts, copied here so that the project stands alone (no file outside the repository is
read). Each entry names where in the paper's text it is stated.
"""

#: static (immobile) streamer, u0 = 0.4 m/s, E_B irrelevant — "Initially, when the streamer tail
#: is not moving, Sh̄_0 = 25.7" (Results, Effect of oscillatory movement)
SH0_STANDARD = 25.7
#: maximum of the overall Sh̄ once vibrating (same paragraph): 28.5 (+11 %); tail section +27 %
SH_MAX_MOVING = 28.5
TAIL_ENHANCEMENT = 0.27
#: local Sh: "maximum local mass transfer (Sh = 110) occurs at the streamer base, exposed
#: frontally"; along the tail "a relatively stable value of Sh between 13–14 and 17–18 for the
#: static and moving cases" (Fig. 5 discussion)
LOCAL_SH_MAX = 110.0
TAIL_SH_STATIC = (13.0, 14.0)
TAIL_SH_MOVING = (17.0, 18.0)
#: static Sh̄_0 ∝ Re^0.42 over u0 = 0.10 … 0.45 m/s (Re 33 … 150); moving: Re^0.63 (E = 4000 Pa),
#: Re^0.74 (E = 1000 Pa) for Re = 80–150 (Mass transfer enhancement … flexibility)
STATIC_RE_EXPONENT = 0.42
MOVING_RE_EXPONENT = {4000.0: 0.63, 1000.0: 0.74}
#: 15–20 % enhancement of the whole structure at the higher velocities
ENHANCEMENT_RANGE = (0.15, 0.20)
#: the paper's converged mesh: 5 µm on Γ_CD, 6.67 µm elsewhere (Model solution)
MESH_INTERFACE = 5.0e-6
MESH_BIOFILM = 6.67e-6
#: inlet velocities of Table 1 [m/s]
VELOCITIES = (0.10, 0.15, 0.20, 0.25, 0.30, 0.35, 0.40, 0.45)
#: "the regions close to the tip of moving structure can reach very significant mass transfer
#: increase of 50–135%" (Fig. 5 discussion)
LOCAL_INCREASE_NEAR_TIP = (0.50, 1.35)
#: the standard case's inlet velocity [m/s] (Table 1; the case of Figs. 2–6)
U0_STANDARD = 0.40
#: the tail's frequency as the Fig. 2 caption's time stamps give it: the tip moves downwards for
#: half an oscillation period from 0.8137 to 0.8159 s, so T = 2 × 2.2 ms [Hz]. Not stated in the
#: text; a reading of the caption (three digits of time, so ± 5 %).
TAIL_FREQUENCY_HZ = 1.0 / (2 * (0.8159 - 0.8137))
