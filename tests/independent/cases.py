"""The independent log cases: each with its kind, hidden effects and parameters, seed and expected verdict.

Expected verdicts follow measured-data.md's definition of right: `no significant discrepancy` for clean logs,
`explained` with exactly the hidden effects for library effects, `unexplained` for an effect the library cannot
name (issue 16). `extra` effects are generator-only (out of the library). `contract_lists_kind` is False where
the contract's "log kinds that show it" table does not list flights for that effect (the brief asks for a flight
of every effect anyway); score.py reports those apart.
"""

HOVER = {"duration_s": 20.0, "hover_height_m": 1.5}
FAST = {"duration_s": 24.0, "hover_height_m": 2.0, "excite_gimbal_deg": 0.8,
        "moves": [(5.0, 7.0, 3.0), (8.0, 10.0, -3.0), (11.0, 13.0, 3.0), (14.0, 16.0, -3.0)]}
# fast moves north and east in turn, so that the air flows along both body axes across the thrust axis (a drag
# fit sees both areas; with north moves only one of them is seen)
FAST_NE = {**FAST, "moves": [(5.0, 7.0, 3.0, 0), (8.0, 10.0, 3.0, 1), (11.0, 13.0, -3.0, 0), (14.0, 16.0, -3.0, 1)]}
LOW = {"duration_s": 22.0, "hover_height_m": 1.5, "low_hover": (0.25, 5.0), "excite_window": (9.0, 15.0)}
GIMBAL_BENCH = {"duration_s": 20.0}
THRUST_BENCH = {"duration_s": 16.0}

CLEAN = "no significant discrepancy"
EXPLAINED = "explained"
UNEXPLAINED = "unexplained"


def _case(name, kind, seed, expected, effects=None, extra=None, profile=None, description="", listed=True):
    return {"name": name, "kind": kind, "seed": seed, "expected": expected, "effects": effects or {},
            "extra": extra or {}, "description": description, "contract_lists_kind": listed,
            "profile": dict(profile or (HOVER if kind == "flight" else
                                        GIMBAL_BENCH if kind == "gimbal_bench" else THRUST_BENCH))}


CASES = [
    # clean flights (white sensor noise only)
    _case("flight_clean_s1", "flight", 101, CLEAN, description="hover with gimbal sweeps"),
    _case("flight_clean_s2", "flight", 102, CLEAN, description="hover with gimbal sweeps, another seed"),
    _case("flight_clean_fast", "flight", 103, CLEAN, profile=FAST, description="fast sideways moves"),
    _case("flight_clean_low", "flight", 104, CLEAN, profile=LOW, description="low hover near the ground"),
    _case("flight_clean_big_sweeps", "flight", 105, CLEAN, profile={**HOVER, "excite_gimbal_deg": 2.5},
          description="larger gimbal sweeps"),
    # one library effect each
    _case("flight_backlash", "flight", 201, EXPLAINED,
          {"gimbal_backlash": {"half_width_rad": [0.006, 0.015, 0.015]}}),
    _case("flight_mount_compliance", "flight", 202, EXPLAINED,
          {"mount_compliance": {"natural_freq_hz": 6.0, "damping_ratio": 0.2}}),
    _case("flight_rate_limit", "flight", 203, EXPLAINED, {"gimbal_rate_limit": {"rate_rad_s": 0.6}},
          profile={**HOVER, "excite_gimbal_deg": 2.0}, listed=False),
    _case("flight_servo_dynamics", "flight", 204, EXPLAINED,
          {"servo_dynamics": {"natural_freq_hz": 5.0, "damping_ratio": 0.5}}, listed=False),
    _case("flight_throttle_delay", "flight", 205, EXPLAINED, {"throttle_delay": {"delay_s": 0.12}},
          profile={**HOVER, "excite_throttle": 0.06}),
    _case("flight_throttle_dynamics", "flight", 206, EXPLAINED, {"throttle_dynamics": {"kc": 8.0, "ke": 3.0}},
          profile={**HOVER, "excite_throttle": 0.06}, listed=False),
    _case("flight_thrust_scale", "flight", 207, EXPLAINED, {"thrust_scale": {"scale": 0.95}}),
    _case("flight_aero_drag", "flight", 208, EXPLAINED, {"aero_drag": {"cda_body_m2": [0.014, 0.36, 0.36]}},
          profile=FAST_NE, description="fast moves north and east"),
    _case("flight_cg_offset", "flight", 209, EXPLAINED, {"cg_offset": {"offset_m": [0.0, 0.012, -0.008]}}),
    _case("flight_gyro_bias", "flight", 210, EXPLAINED, {"gyro_bias": {"bias_rad_s": [0.004, -0.003, 0.002]}}),
    _case("flight_ground_effect", "flight", 211, EXPLAINED,
          {"ground_effect": {"gain": 0.2, "height_scale_m": 0.25}},
          profile={**LOW, "duration_s": 25.0, "landing_margin_s": 3.0, "ref_floor_m": -1.0},
          description="low hover near the ground; the reference descends below it to land through the cushion"),
    _case("flight_thrust_misalignment", "flight", 212, EXPLAINED,
          {"thrust_misalignment": {"angle_rad": [0.02, -0.015]}}),
    _case("flight_servo_reaction_1", "flight", 213, EXPLAINED, {"servo_reaction_torque": {"inertia_scale": 1.0}},
          profile={**HOVER, "excite_gimbal_deg": 2.5}),
    _case("flight_servo_reaction_2p5", "flight", 214, EXPLAINED,
          {"servo_reaction_torque": {"inertia_scale": 2.5}}, profile={**HOVER, "excite_gimbal_deg": 2.5}),
    # two library effects
    _case("flight_cg_and_scale", "flight", 301, EXPLAINED,
          {"cg_offset": {"offset_m": [0.0, 0.01, 0.01]}, "thrust_scale": {"scale": 0.95}}),
    _case("flight_bias_and_delay", "flight", 302, EXPLAINED,
          {"gyro_bias": {"bias_rad_s": [-0.003, 0.004, 0.003]}, "throttle_delay": {"delay_s": 0.1}},
          profile={**HOVER, "excite_throttle": 0.06}),
    _case("flight_backlash_and_misalignment", "flight", 303, EXPLAINED,
          {"gimbal_backlash": {"half_width_rad": [0.005, 0.012, 0.012]},
           "thrust_misalignment": {"angle_rad": [-0.02, 0.02]}}),
    # out of the library
    _case("flight_ool_roll_swirl", "flight", 401, UNEXPLAINED,
          extra={"roll_swirl_torque": {"torque_per_N_m": 0.002}},
          description="engine swirl: a roll torque of 2 mm x total thrust"),
    _case("flight_ool_thrust_ripple", "flight", 402, UNEXPLAINED,
          extra={"thrust_ripple": {"amplitude": 0.06, "freq_hz": 1.3}},
          description="thrust ripple: 6 % at 1.3 Hz"),
    _case("flight_ool_inertia_error", "flight", 403, UNEXPLAINED,
          extra={"inertia_error": {"scale": [1.0, 1.3, 1.3]}},
          description="pitch and yaw inertia 30 % above the model's"),
    # bench logs
    _case("gimbal_bench_clean", "gimbal_bench", 501, CLEAN),
    _case("gimbal_bench_backlash", "gimbal_bench", 502, EXPLAINED,
          {"gimbal_backlash": {"half_width_rad": [0.01, 0.03, 0.03]}}),
    _case("gimbal_bench_rate_limit", "gimbal_bench", 503, EXPLAINED, {"gimbal_rate_limit": {"rate_rad_s": 0.4}}),
    _case("gimbal_bench_servo_dynamics", "gimbal_bench", 504, EXPLAINED,
          {"servo_dynamics": {"natural_freq_hz": 6.0, "damping_ratio": 0.45}}),
    _case("thrust_bench_clean", "thrust_bench", 601, CLEAN),
    _case("thrust_bench_delay", "thrust_bench", 602, EXPLAINED, {"throttle_delay": {"delay_s": 0.08}}),
    _case("thrust_bench_dynamics", "thrust_bench", 603, EXPLAINED, {"throttle_dynamics": {"kc": 12.0, "ke": 3.5}}),
    _case("thrust_bench_scale", "thrust_bench", 604, EXPLAINED, {"thrust_scale": {"scale": 0.9}}),
]

BY_NAME = {c["name"]: c for c in CASES}
REPRESENTATIVE = ["flight_clean_s1", "flight_cg_offset", "flight_ool_roll_swirl"]

assert len(BY_NAME) == len(CASES), "case names must be unique"
