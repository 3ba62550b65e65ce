# Holybro X500-class quadrotor (numbers from PX4's gz x500 SITL model, model.sdf and airframe 4001).
# Every field: value + description + unit. Loaded by sim_bridge.flight.params.load_vehicle_params.
name:
  value: x500
  description: Airframe name, for logs only.
  unit: "-"
mass_kg:
  value: 2.064
  description: Take-off mass (base 2.0 kg + four 16 g rotors).
  unit: kg
inertia_kg_m2:
  value: [0.02167, 0.02167, 0.04]
  description: Principal moments of inertia about body FLU x, y, z (products of inertia are zero).
  unit: kg m^2
arm_length_m:
  value: 0.246
  description: Distance from the centre of mass to each rotor axis (rotors at +-45 deg, X layout).
  unit: m
rotor_thrust_max_n:
  value: 8.55
  description: Static thrust of one rotor at full command (motorConstant 8.54858e-6 x 1000^2 rad^2/s^2).
  unit: N
rotor_drag_torque_coeff_m:
  value: 0.016
  description: Rotor drag (yaw) torque per unit thrust, torque = c * thrust (PX4 momentConstant).
  unit: m
motor_time_constant_s:
  value: 0.0125
  description: First-order time constant of the rotor thrust response to a command (PX4 timeConstantUp).
  unit: s
linear_drag_coeff_n_s_m:
  value: [0.30, 0.30, 0.50]
  description: Linear aerodynamic drag per unit airspeed along body FLU x, y, z, force = -c * v_air_body.
  unit: N s/m
angular_drag_coeff_n_m_s_rad:
  value: [0.002, 0.002, 0.003]
  description: Linear rotational damping about body FLU x, y, z, torque = -c * omega.
  unit: N m s/rad
