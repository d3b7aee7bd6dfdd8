# Golden trajectories: what the batch engine computes today for these cases, kept so that a change of
# how the physics is stated or executed (issue 12: one statement of each model) can be checked to
# reproduce them within 1e-12 relative. Each case: a scenario file (next to this file, else under
# config/), a duration,
# the model choice and parameter overrides (full names, as `eps-sim run -p`). Regenerated only when the
# physics changes on purpose: `.venv/bin/python scripts/make_golden.py` (the commit says why).
# Every EVERY-th step is kept (an error at any step propagates into the later ones).
every: 10
cases:
  linear_bicycle_angle_step:
    scenario: scenarios/seed000_step_bicycle.yaml
    duration: 2.0
  linear_roll3dof_angle_step:
    scenario: scenarios/step_steer.yaml
    duration: 2.0
  brush_roll3dof_torque_sine:
    scenario: ../short_torque_brush.yaml
    duration: 2.0
  magic_formula_roll3dof_angle_step:
    scenario: scenarios/step_steer.yaml
    duration: 2.0
    model: {dof: roll3dof, linear: false, tyre_model: magic_formula}
  brush_bicycle_angle_step_column_friction:
    scenario: scenarios/seed000_step_bicycle.yaml
    duration: 2.0
    model: {dof: bicycle, linear: false, tyre_model: brush}
    overrides: {vehicle.steering.column_coulomb_friction: 0.4}
  linear_roll3dof_torque_sine_column_friction:
    scenario: ../short_torque_brush.yaml
    duration: 2.0
    model: {dof: roll3dof, linear: true}
    overrides: {vehicle.steering.column_coulomb_friction: 0.2}
