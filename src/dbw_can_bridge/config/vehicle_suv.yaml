# A mid-size SUV, for robustness campaigns on a heavier, slower-responding plant.
#   mass 2100 kg, Cd*A 1.0 m^2 (Cd 0.35 x 2.85 m^2), Crr 0.012 (all-season tyres),
#   4 x 4 launch limit 6000 N (~2.8 m/s^2), 150 kW, brake 7.5 m/s^2,
#   powertrain tau 0.35 s + dead time 0.08 s (turbo lag), brake tau 0.18 s + 0.04 s.
name: suv
mass_kg: 2100.0
rotating_mass_factor: 1.05
drag_area_m2: 1.0
air_density_kg_m3: 1.2
rolling_resistance_coeff: 0.012
gravity_m_s2: 9.81
max_drive_force_n: 6000.0
max_drive_power_w: 150000.0
throttle_map_pct:            [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0]
throttle_map_force_fraction: [0.0, 0.04, 0.10, 0.18, 0.27, 0.37, 0.48, 0.60, 0.73, 0.86, 1.00]
max_brake_decel: 7.5
throttle_tau_s: 0.35
throttle_dead_time_s: 0.08
brake_tau_s: 0.18
brake_dead_time_s: 0.04
grade_pct: 0.0
grade_profile: []
