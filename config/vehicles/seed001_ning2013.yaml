# The car of seed 001: Ning & Tan (2013), "EPS system dynamics model and its zero-point stability",
# parameter list of §2. Entries marked `chosen: true` are not given by the seed.
format: eps_sim/vehicle/1
name: seed001_ning2013
description: "Seed 001 car (m = 2000 kg, L1 = 1.0 m, L2 = 1.8 m, K_f = K_r = 140000 N/rad) with its column EPS"

body:
  mass:             {value: 2000.0, unit: kg, source: "001 §2 (m)"}
  yaw_inertia:      {value: 3000.0, unit: "kg*m^2", source: "001 §2 (I_z)"}
  cg_to_front_axle: {value: 1.0, unit: m, source: "001 §2 (L1)"}
  cg_to_rear_axle:  {value: 1.8, unit: m, source: "001 §2 (L2)"}
  sprung_mass:      {value: 1800.0, unit: kg, chosen: true, source: "chosen", note: "2-DOF in the seed; 90 % of m"}
  roll_inertia:     {value: 700.0, unit: "kg*m^2", chosen: true, source: "chosen", note: "only used by the 3-DOF model"}
  cg_height:        {value: 0.6, unit: m, chosen: true, source: "chosen", note: "only used by the 3-DOF model"}
  roll_axis_height: {value: 0.1, unit: m, chosen: true, source: "chosen", note: "only used by the 3-DOF model"}
  track_width:      {value: 1.6, unit: m, chosen: true, source: "chosen", note: "only used by the 3-DOF model"}
  gravity:          {value: 9.807, unit: "m/s^2", chosen: true, source: "chosen", note: "as seed 000"}

tyres:
  model: linear
  front_cornering_stiffness: {value: 140000.0, unit: N/rad, source: "001 §2 (K_f, axle)"}
  rear_cornering_stiffness:  {value: 140000.0, unit: N/rad, source: "001 §2 (K_r, axle)"}
  friction_coefficient:      {value: 1.0, unit: "1", chosen: true, source: "chosen", note: "001 §1.2 mu, no value given"}
  contact_half_length:       {value: 0.024, unit: m, chosen: true, source: "chosen", note: "a/3 = d = 0.008 m"}
  pneumatic_trail:           {value: 0.008, unit: m, source: "001 §2 (d), read as the tyre trail of T_z"}
  front_mechanical_trail:    {value: 0.0, unit: m, chosen: true, source: "chosen", note: "d taken as the whole trail"}

roll:
  roll_stiffness: {value: 110000.0, unit: "N*m/rad", chosen: true, source: "chosen",
                   note: "about 5 deg/g with m_s = 1800 kg, h' = 0.5 m; only used by the 3-DOF model"}
  roll_damping:   {value: 5000.0, unit: "N*m*s/rad", chosen: true, source: "chosen", note: "only used by the 3-DOF model"}

steering:
  handwheel_inertia:       {value: 0.0298, unit: "kg*m^2", source: "001 §2 (J_h)"}
  handwheel_damping:       {value: 0.0261, unit: "N*m*s/rad", source: "001 §2 (B_h)"}
  torsion_bar_stiffness:   {value: 115.0, unit: "N*m/rad", source: "001 §2 (K_s; printed N*m*s/rad, NOTES.md)"}
  column_inertia:          {value: 0.0044, unit: "kg*m^2", source: "001 §2 (J_c)"}
  column_damping:          {value: 0.3, unit: "N*m*s/rad", source: "001 §2 (B_c)"}
  motor_inertia:           {value: 0.00005, unit: "kg*m^2", source: "001 §2 (J_m)"}
  motor_damping:           {value: 0.02, unit: "N*m*s/rad", source: "001 §2 (B_m)"}
  motor_gear_ratio:        {value: 30.0, unit: "1", source: "001 §2 (G_a)"}
  steering_ratio:          {value: 15.0, unit: "1", source: "001 §2 (G_b)"}
  motor_resistance:        {value: 0.15, unit: ohm, source: "001 §2 (R)"}
  motor_inductance:        {value: 0.0, unit: H, source: "001 §1.3 (inductance neglected)"}
  motor_back_emf_constant: {value: 0.02, unit: "V*s/rad", source: "001 §2 (K_e)"}
  motor_torque_constant:   {value: 0.02, unit: "N*m/A", source: "001 §2 (K_a)"}
  handwheel_radius:        {value: 0.19, unit: m, source: "chosen", chosen: true, note: "a 380 mm steering wheel (neither seed gives one); the override effort of eps-sim analyze --steering-limits"}
