"""The columns of the results table, declared once: each column's dtype, in order, and
which columns are times, which settings and which the deterministic accuracy metrics
(``zmpbench compare``). :mod:`zmpbench.results` owns the file they are written to."""

from __future__ import annotations

#: every column of the results table and its dtype, in order
COLUMNS: dict[str, str] = {
    "experiment": "string",
    "scenario": "string",
    "generator": "string",
    "params": "string",
    "status": "string",
    "error": "string",
    "preview_samples": "Int64",
    "preview_s": "float64",
    "n_samples": "Int64",
    "dt_s": "float64",
    "com_height_m": "float64",
    "zmp_rms_m": "float64",
    "zmp_max_m": "float64",
    "zmp_realized_rms_m": "float64",
    "zmp_realized_max_m": "float64",
    "zmp_claimed_rms_m": "float64",
    "zmp_claimed_max_m": "float64",
    "consistency_max_m": "float64",
    "com_rms_m": "float64",
    "com_max_m": "float64",
    "support_violation_max_m": "float64",
    # a generator that places its own footsteps (mpc-stepping): against its chosen feet
    "support_violation_chosen_max_m": "float64",
    "footstep_shift_max_m": "float64",
    "robot": "string",
    # with a robot: the swing feet's peak height above the ground [m] in its whole-body
    # evaluation (zmpbench.robots.swing; default 0.05), a setting of the run
    "swing_clearance_m": "float64",
    "design_com_height_m": "float64",
    "zmp_multibody_rms_m": "float64",
    "zmp_multibody_max_m": "float64",
    "support_violation_multibody_max_m": "float64",
    "ik_residual_max_m": "float64",
    "zmp_model_gap_max_m": "float64",
    "wholebody_ms": "float64",
    # the physics stage (zmpbench.robots.physics): the pattern executed in MuJoCo
    "stabilizer": "string",
    "fell": "boolean",
    "fall_time_s": "float64",
    "steps_completed": "Int64",
    "cop_ref_rms_m": "float64",
    "cop_ref_p95_m": "float64",
    "cop_multibody_rms_m": "float64",
    "cop_multibody_p95_m": "float64",
    "com_tracking_rms_m": "float64",
    "com_tracking_max_m": "float64",
    "cop_margin_min_m": "float64",
    "cop_outside_s": "float64",
    "torque_saturation_frac": "float64",
    "foot_slip_max_m": "float64",
    "tilt_max_deg": "float64",
    "physics_s_per_s": "float64",
    "physics_cpu_s_per_s": "float64",
    "start_offset_m": "float64",
    "loop": "string",
    "survived": "boolean",  # fall_time_s above: of the plant in closed loop
    "zmp_saturated_frac": "float64",
    "dcm_outside_max_m": "float64",
    "com_deviation_max_m": "float64",
    "recovery_time_s": "float64",
    "plant_us_median": "float64",
    "push_direction": "string",
    "push_phase": "string",
    "push_step": "Int64",
    "kick_t_s": "float64",
    "kick_max_m_s": "float64",
    "kick_trials": "Int64",
    "kick_max_cart_table_m_s": "float64",
    "kick_cart_table_trials": "Int64",
    "jerk_rms_m_s3": "float64",
    "acc_max_m_s2": "float64",
    "import_ms": "float64",
    "setup_ms": "float64",
    "compute_ms": "float64",
    "compute_ms_iqr": "float64",
    "compute_ms_per_s": "float64",
    "step_us_median": "float64",
    "step_us_iqr": "float64",
    "step_us_p99": "float64",
    "step_us_max": "float64",
    "driver_us_mean": "float64",
    "added_us_mean": "float64",
    "repeats": "Int64",
    "peak_rss_mb": "float64",
    "wall_ms": "float64",
    "slots": "Int64",
    "own_core": "boolean",
}
for _prefix in ("zmp", "zmp_realized", "zmp_claimed", "com"):
    for _axis in ("x", "y"):
        COLUMNS[f"{_prefix}_rms_{_axis}_m"] = "float64"
        COLUMNS[f"{_prefix}_max_{_axis}_m"] = "float64"
COLUMNS.update(
    {
        "extras": "string",
        "trajectory_file": "string",
        "zmpbench_version": "string",
        "machine": "string",
        "machine_info": "string",
        "measured_at": "string",
        "command": "string",
        "packages": "string",
        "run_key": "string",
        "measured_in": "string",
    }
)

#: columns that measure time, which differ between otherwise identical runs
TIMING_COLUMNS = (
    "import_ms",
    "setup_ms",
    "compute_ms",
    "compute_ms_iqr",
    "compute_ms_per_s",
    "step_us_median",
    "step_us_iqr",
    "step_us_p99",
    "step_us_max",
    "driver_us_mean",
    "added_us_mean",
    "peak_rss_mb",
    "wholebody_ms",
    "plant_us_median",
    "wall_ms",
    "physics_s_per_s",
    "physics_cpu_s_per_s",
)
#: columns that say what was run (inputs, and what follows from them), not what it gave
SETTING_COLUMNS = (
    "preview_samples",
    "preview_s",
    "n_samples",
    "dt_s",
    "com_height_m",
    "design_com_height_m",
    "swing_clearance_m",
    "repeats",
    "slots",
    "push_step",
    "kick_t_s",
)
#: a CoM this far from the exact solution [m] has diverged: a failure, not a trade-off. A
#: diverged run's digits are rounding amplified like exp(w t), so they differ between CPUs
DIVERGED_M = 1.0
#: accuracy columns computed through an iterative solver, with the change below which two
#: machines' values are the same result [m]: the whole-body IK converges to a residual of
#: 1e-9 m per tick (``zmpbench.robots.ik``), which the multibody ZMP carries at that order
SOLVER_TOLERANCE_M = {
    "zmp_multibody_rms_m": 1e-8,
    "zmp_multibody_max_m": 1e-8,
    "support_violation_multibody_max_m": 1e-8,
    "ik_residual_max_m": 1e-8,
    "zmp_model_gap_max_m": 1e-8,
}
#: metrics of the computed trajectory (errors, effort, IK residual): every numeric column
#: that is neither a time nor a setting. They are deterministic, the same on any machine
#: (``zmpbench compare`` flags any change of one).
ACCURACY_COLUMNS = tuple(
    c
    for c, t in COLUMNS.items()
    if t in ("float64", "Int64") and c not in TIMING_COLUMNS and c not in SETTING_COLUMNS
)
