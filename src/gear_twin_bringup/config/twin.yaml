# Parameters of the gear_twin live graph (ros2 param file format), used by
# launch/twin.launch.py and by `gear-twin-sim graph`. Default: the paper's FZG case,
# C-type gear with the paper pit on one pinion tooth, 30 Hz input, load stage 7.
twin_sim:
  ros__parameters:
    scenario_file: ''          # a scenario TOML (docs/scenario.md); '' = the default scenario.
                               # With a file, the values below override it only where they
                               # differ from their defaults (which they are here)
    gear_file: ''              # gear pair: packaged name (fzg_c, fzg_a) or path; '' = the scenario's
    rig_file: ''               # rig: packaged name (fzg_rig, ...) or path; '' = the scenario's
    load_stage: 7              # FZG load stage 4..10 (sets the pinion torque of Table 2)
    pinion_torque_nm: 0.0      # > 0 overrides the load stage's torque, N m
    speed_hz: 30.0             # pinion (input) speed, Hz
    pit: paper                 # none | paper | path to a pit TOML file
    encoder_imperfections: ''  # '' = ideal encoders, or JSON of EncoderImperfections fields
    seed: 0                    # seed of every random thing in the scenario
    duration_s: 0.0            # stop after this much simulated time, s (0 = run until stopped)
    batch_s: 0.05              # simulated time per published edge batch, s. 50 ms: the
                               # consumers' cost is mostly per message (docs/performance.md,
                               # "Live graph under load"); 10 ms needs about twice the CPU
    real_time: true            # pace to the wall clock; false = as fast as possible
    min_subscribers: 1         # wait for te_node on both edge topics before the first step
    wait_for_subscribers_s: 15.0
    start_delay_s: 1.0         # then let the other nodes finish discovery
te_node:
  ros__parameters:
    interpolation: linear      # gear-angle interpolation of Eq. 6: linear (paper) | cubic
    min_subscribers: 1         # hold TE at start-up until diagnostics_node listens
    status_period_s: 1.0
diagnostics_node:
  ros__parameters:
    window_hunting_periods: 10 # 30 pinion revolutions = 1 s at 30 Hz for 16/24
    hop_hunting_periods: 0     # 0 = no overlap
    spectrum_max_harmonic: 12.0
