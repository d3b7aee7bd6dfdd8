# The car of seed 000: Luo & Chen (2020), "Analysis of vehicle ride and handling based on the
# Bicycle Model and a 3-DOF model". Every entry: value, SI unit, source. Entries marked
# `chosen: true` are not given by the seed; `note` says why the value was picked.
format: eps_sim/vehicle/1
name: seed000_luo2020
description: "Seed 000 passenger car (M = 1000 kg, l = 2.5 m); steering system borrowed from seed 001"

body:
  mass:             {value: 1000.0, unit: kg, source: "000 §1.1 (M, curb mass); eq. 18 worked example"}
  sprung_mass:      {value: 900.0, unit: kg, source: "000 §1.3 (m_s); NOTES.md: also the corner mass of eq. 3-4"}
  yaw_inertia:      {value: 1560.0, unit: "kg*m^2", chosen: true, source: "chosen",
                     note: "seed 000 gives no I_z; I_z = M*a*b (dynamic index 1), a common passenger-car value"}
  cg_to_front_axle: {value: 1.2, unit: m, source: "000 §2 (a); NOTES.md 'Axle distances'"}
  cg_to_rear_axle:  {value: 1.3, unit: m, source: "000 §2 (b); NOTES.md 'Axle distances'"}
  roll_inertia:     {value: 400.0, unit: "kg*m^2", chosen: true, source: "chosen",
                     note: "seed 000 gives no I_sx; ~175 kg*m^2 about the sprung CG plus m_s*h'^2 = 225"}
  cg_height:        {value: 0.75, unit: m, source: "000 §1.3 (h1)"}
  roll_axis_height: {value: 0.25, unit: m, source: "000 §1.3 (h2)"}
  track_width:      {value: 1.3, unit: m, source: "000 §1.3-1.4 (T_s = T_CS = 1.3 m)"}
  gravity:          {value: 9.807, unit: "m/s^2", source: "000 §2.1.2 (deg/g conversion) and §1.3"}

tyres:
  model: linear
  front_cornering_stiffness: {value: 50000.0, unit: N/rad, source: "000 §2.1.2, eq. 18-19 (C_aF per axle)"}
  rear_cornering_stiffness:  {value: 50000.0, unit: N/rad, source: "000 §2.1.2, eq. 18-19 (C_aR per axle)"}
  front_camber_stiffness:    {value: 5000.0, unit: N/rad, chosen: true, source: "chosen",
                              note: "not given; about 1/10 of the cornering stiffness, typical of radial tyres"}
  rear_camber_stiffness:     {value: 5000.0, unit: N/rad, chosen: true, source: "chosen", note: "as front"}
  friction_coefficient:      {value: 1.0, unit: "1", chosen: true, source: "chosen", note: "dry asphalt"}
  contact_half_length:       {value: 0.075, unit: m, chosen: true, source: "chosen",
                              note: "brush tyre; gives a zero-slip pneumatic trail a/3 = 0.025 m"}
  pneumatic_trail:           {value: 0.025, unit: m, chosen: true, source: "chosen",
                              note: "linear tyre; equal to the brush tyre's a/3"}
  front_mechanical_trail:    {value: 0.02, unit: m, chosen: true, source: "chosen", note: "typical caster trail"}
  magic_formula_file: tyres/passenger_205_55r16.yaml

roll_kinematics:
  roll_steer_front:   {value: 0.1, unit: rad/rad, chosen: true, source: "chosen (000 eq. 26 gives no value)",
                       note: "front roll understeer, typical MacPherson 0.05-0.15"}
  roll_steer_rear:    {value: 0.0, unit: rad/rad, chosen: true, source: "chosen (000 eq. 31)", note: "twist beam, ~0"}
  roll_camber_front:  {value: 0.8, unit: rad/rad, chosen: true, source: "chosen (000 eq. 27)",
                       note: "camber change per roll angle of a MacPherson strut"}
  roll_camber_rear:   {value: 0.8, unit: rad/rad, chosen: true, source: "chosen (000 eq. 32)", note: "as front"}
  roll_lateral_front: {value: 0.0, unit: m/rad, chosen: true, source: "chosen (000 eq. 25)", note: "not given; neglected"}
  roll_lateral_rear:  {value: 0.0, unit: m/rad, chosen: true, source: "chosen (000 eq. 30)", note: "not given; neglected"}

suspension:
  front_ride_frequency:    {value: 1.0, unit: Hz, source: "000 §1.1 (f_n front)"}
  rear_ride_frequency:     {value: 1.2, unit: Hz, source: "000 §1.2 (f_n rear)"}
  tyre_vertical_stiffness: {value: 150000.0, unit: N/m, source: "000 §1.1-1.2 (K_t)"}
  spring_track:            {value: 1.3, unit: m, source: "000 §1.3 (T_s)"}
  damper_track:            {value: 1.3, unit: m, source: "000 §1.4 (T_CS)"}
  front_damping:           {value: 920.0, unit: "N*s/m", source: "000 §1.4 (c_s|f)"}
  rear_damping:            {value: 1050.0, unit: "N*s/m", source: "000 §1.4 (c_s|r, printed kg/s)"}
  rear_anti_roll_bar:      {value: 0.0, unit: "N*m/rad", source: "000 §1.3 (k_t,ARB,r = 0)"}
  roll_gradient:           {value: 5.0, unit: deg/g, source: "NOTES.md: the K_t = 54984.12 N*m/rad of 000 §1.3 is a 5 deg/g target"}

steering:
  handwheel_inertia:       {value: 0.0298, unit: "kg*m^2", source: "001 §2 parameter list (J_h)", chosen: true,
                            note: "seed 000 has no steering data; the seed-001 column EPS is used"}
  handwheel_damping:       {value: 0.0261, unit: "N*m*s/rad", source: "001 §2 (B_h)", chosen: true, note: "seed 001's column EPS (as handwheel_inertia)"}
  torsion_bar_stiffness:   {value: 115.0, unit: "N*m/rad", source: "001 §2 (K_s; printed N*m*s/rad)", chosen: true, note: "seed 001's column EPS (as handwheel_inertia)"}
  column_inertia:          {value: 0.0044, unit: "kg*m^2", source: "001 §2 (J_c)", chosen: true, note: "seed 001's column EPS (as handwheel_inertia)"}
  column_damping:          {value: 0.3, unit: "N*m*s/rad", source: "001 §2 (B_c)", chosen: true, note: "seed 001's column EPS (as handwheel_inertia)"}
  motor_inertia:           {value: 0.00005, unit: "kg*m^2", source: "001 §2 (J_m)", chosen: true, note: "seed 001's column EPS (as handwheel_inertia)"}
  motor_damping:           {value: 0.02, unit: "N*m*s/rad", source: "001 §2 (B_m)", chosen: true, note: "seed 001's column EPS (as handwheel_inertia)"}
  motor_gear_ratio:        {value: 30.0, unit: "1", source: "001 §2 (G_a)", chosen: true, note: "seed 001's column EPS (as handwheel_inertia)"}
  steering_ratio:          {value: 15.0, unit: "1", source: "001 §2 (G_b)", chosen: true, note: "seed 001's column EPS (as handwheel_inertia)"}
  motor_resistance:        {value: 0.15, unit: ohm, source: "001 §2 (R)", chosen: true, note: "seed 001's column EPS (as handwheel_inertia)"}
  motor_inductance:        {value: 0.0, unit: H, source: "001 §1.3 (inductance neglected)", chosen: true,
                            note: "seed 001 neglects it: the motor current follows the voltage at once"}
  motor_back_emf_constant: {value: 0.02, unit: "V*s/rad", source: "001 §2 (K_e)", chosen: true, note: "seed 001's column EPS (as handwheel_inertia)"}
  motor_torque_constant:   {value: 0.02, unit: "N*m/A", source: "001 §2 (K_a)", chosen: true, note: "seed 001's column EPS (as handwheel_inertia)"}
  handwheel_radius:        {value: 0.19, unit: m, source: "chosen", chosen: true, note: "a 380 mm steering wheel (neither seed gives one); the override effort of eps-sim analyze --steering-limits"}
