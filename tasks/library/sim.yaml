# yaml-language-server: $schema=../schema/task.schema.json
# The simulated world (backend `sim`): physics, world layout, hand servos and
# fingertip sensor models. Every value is physical; docs/calibration.md says
# where each comes from or what it was calibrated against.
sim:
  physics:
    timestep_s: 0.002
    integrator: implicitfast       # stiff servos and springs stay stable at 2 ms
    cone: elliptic             # with noslip: holds up to the Coulomb limit without creep
    noslip_iterations: 3
    solver_iterations: 30
    contact_solref: [0.004, 1.0]        # rigid-ish contact: compliance lives in the skins
    contact_solimp: [0.95, 0.99, 0.001, 0.5, 2.0]
    deformable_solref: [0.02, 0.7]      # thin-walled objects (cup, bottle) yield mm under a finger
    deformable_solimp: [0.5, 0.95, 0.006, 0.5, 2.0]
  world:
    table_top_z_m: -0.10                # table surface in the arm base frame
    grasp_region_xy_m: [0.80, 0.30]     # where objects are placed
    grasp_height_m: 0.055               # height of the hand's grasp centre above the table
    placement_offset_mm: 4              # seeded offset, uniform in a disc of this radius
    placement_yaw_deg: 5                # seeded rotation about the vertical, ±
    drop_below_table_m: 0.02            # object lower than the table top by this → dropped (fell off)
    imu_noise_deg: 0.05                 # IMU yaw/pitch noise (std), a MEMS IMU's orientation jitter
  hand:
    proximal_range_rad: 1.6             # joint angle at Maestro 4200 (0 at 7950)
    distal_range_rad: 1.6
    servo_stiffness_nm_per_rad: 65      # the finger's structural stiffness behind the lead screw
    servo_damping_nms_per_rad: 9
    servo_stall_force_n: 28             # the linear servos' stall force (micro linear servos: 18-80 N); calibrated
    servo_lever_mm: [8.75, 5.5]         # [proximal, distal] lever of the rod on the joint: stall 0.245 / 0.154 N·m
    servo_backdrive_fraction: 0.55      # back-drive force / stall force of the lead screw (L16 data sheet: 0.46-0.62)
    armature_kgm2: 0.01                 # reflected lead-screw inertia
    feedback_slope: -6.3                # target = intercept + slope · raw (docs/devices.md, AR10)
    feedback_intercept: 8250
    feedback_noise_raw: 0.6             # potentiometer noise, 10-bit counts (std)
    link_mass_g: 25
  fingertips:
    biotac_sp:
      skin: silicone
      host_latency_s: 0.08              # SPI adapter → sensors PC → ROS → grasp node
      mass_g: 9.5
      skin_stiffness_n_per_mm: 1.5      # fluid-filled skin over the core
      skin_travel_mm: 1.4               # then the skin touches the core
      skin_damping_ns_per_m: 2.0
      patch_radius_mm: 4                # torsional friction length
      electrode_rest_counts: [2300, 3200]
      electrode_floor_counts: 300
      electrode_saturation_n: 0.8       # local force that takes an electrode 63 % of the way to the floor
      electrode_spread_mm: 2.5          # how far an electrode feels a contact (Gaussian σ)
      electrode_noise_counts: 4
      pdc_rest_counts: 2000
      pdc_counts_per_n: 150             # linear up to the knee
      pdc_knee_n: 2.0
      pdc_counts_per_n_above_knee: 30
      pdc_noise_counts: 3
      pac_rest_counts: 2048
      pac_counts_per_n_s: 3.0           # high-passed pressure: counts per N/s of force change
      pac_slip_counts_per_m_s: 4000     # vibration amplitude per m/s of slip speed
      pac_noise_counts: 5
      tdc_rest_counts: 2500
      tac_rest_counts: 2048
      tdc_counts_per_k: 40
      tac_counts_per_k_s: 400
      thermal_noise_counts: 2
      skin_start_temp_c: 31
      ambient_temp_c: 22
      contact_heat_rate_per_s: 0.3      # 1/time constant of skin temperature toward the object's
      core_heat_rate_per_s: 0.05        # 1/time constant of skin temperature back to the core's
    wts_ft:
      skin: rubber
      host_latency_s: 0.04              # serial → forwarding board → Ethernet → grasp node
      mass_g: 28
      size_mm: [30, 16, 12]             # the sensing face: the 27.2 x 13.6 mm cell matrix and a 1.2-1.4 mm rim; thickness
      skin_stiffness_n_per_mm: 20       # thin rubber cover on a rigid pad
      skin_travel_mm: 0.4
      skin_damping_ns_per_m: 4.0
      patch_radius_mm: 3
      cell_pitch_mm: 3.4
      cell_threshold_kpa: 1.5           # below this a cell reads 0
      cell_counts_per_kpa: 215
      cell_spread_mm: 2.5               # pressure spread of one contact point (Gaussian σ)
      face_angle_deg: 35                # contacts whose normal is further off the face normal give nothing
      cell_noise_counts: 6
