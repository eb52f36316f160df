# ABLE upper-limb exoskeleton, two DoF (shoulder flexion/extension = axis 3, elbow = axis 4),
# expressed in human joint conventions (q = 0 arm hanging / elbow straight, + = flexion).
# Source: reference facts §5 (the ABLE public controller code). No spec sheet is public:
# every value marked ASSUMED is a documented modelling choice, fixed before any experiment.
upper_length: 0.30        # m, axis 3 link length (identified, facts §5)
upper_mass: 2.0           # kg, ASSUMED (upper link incl. screw-cable drive)
upper_com: 0.15           # m from the shoulder axis, ASSUMED (mid-link)
upper_inertia: 0.02       # kg m^2 about the CoM, ASSUMED
fore_mass: 1.541          # kg, axis 4 mass (identified, facts §5)
fore_com: 0.12            # m from the elbow axis, ASSUMED
fore_inertia: 0.01        # kg m^2 about the CoM, ASSUMED
viscous: [0.1225, 0.0366] # N m s/rad, axis 3 / axis 4 viscous friction (identified, facts §5)
coulomb: [0.05, 0.05]     # N m, static friction ("adherence") 0.05 identified on axis 4, ASSUMED same on axis 3
coulomb_velocity: 0.01    # rad/s, width of the smooth (tanh) Coulomb model, ASSUMED
# Robot axis ranges from the code: axis 3 [-2.25, 0.16], axis 4 [-0.69, 1.50] (rad). Mapped to
# human conventions: shoulder = -axis3, elbow = axis4 + 0.69 (ASSUMED zero offsets).
q_min: [-0.16, 0.0]
q_max: [2.25, 2.19]
torque_limit: [40.0, 25.0] # N m, actuator saturation, ASSUMED (Maxon RE40, reduction ~70)
slew_limit: [400.0, 400.0] # N m/s, command slew-rate limit, ASSUMED
viscous_mode_damping: [5.0, 4.0] # N m s/rad, B of the training viscous mode, ASSUMED (chosen, before any experiment, so that random tracking needs tens of N m at the shoulder and up to 10-20 N m at the elbow, the ranges of the dataset)
torque_sensor_noise: 0.05 # N m std of the interaction-torque sensor, ASSUMED (ATI F/T)
torque_sensor_cutoff: 50.0 # Hz, first-order filter on the sensor reading, ASSUMED
