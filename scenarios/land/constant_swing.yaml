# yaml-language-server: $schema=../scenario.schema.json
# The paper's Fig. 13: legs swing at constant rates, omega_in = 1.17 rad/s and
# omega_out = 0.975 rad/s, with the ~150 ms pause before each kick. The speed should
# be steady after two swing periods.
#   one swing period T = (11pi/40 - 3pi/20) / 1.17 + (11pi/40 - 3pi/20) / 0.975 + 0.15 = 0.889 s
name: constant_swing
description: Fig. 13, velocity response with given swing angular velocity
duration: 20.0
step: 0.001
controllers:
  motor:
    impl: pid
setpoints:
  omega_in: 1.17
  omega_out: 0.975
log: [v, x, phi_l, phi_r, omega_l, omega_r, beta_l, u_motor_l, u_motor_r, i_l, F_forward, N]
log_interval: 0.005
checks:
  - name: speed settles within two swing periods
    kind: settling
    signal: v
    average: 0.889      # one swing period: the speed oscillates within each period
    tolerance: 0.05     # cycle-averaged speed within 5 % of its final value
    max: 1.778          # two swing periods
  # the legs swing as commanded (Fig. 13 is the speed "with given swing angular velocity"): a
  # motor that swings them at other rates, over another range or without the pause must not
  # pass. The PID lags after each reversal and catches up: over the middle of a stroke it is
  # 5.4 % (in) and 7.1 % (out) faster than the reference, so each stroke within -3..+10 % of its
  # setpoint (one rate both ways cannot meet both: the setpoints are 20 % apart); the period,
  # the reference's 0.888 s, to 3 %; the range, the paper's 3pi/20..11pi/40 (0.393 rad wide),
  # which the PID overshoots by 6-11 mrad at the ends (+4.4 %), also -3..+10 %
  - {name: kick at omega_in (each stroke -3..+10 %), kind: swing, metric: inward_rate, setpoint: omega_in,
     signal: phi_l, window: [end-10, end], min: -0.03, max: 0.10}
  - {name: return at omega_out (each stroke -3..+10 %), kind: swing, metric: outward_rate, setpoint: omega_out,
     signal: phi_l, window: [end-10, end], min: -0.03, max: 0.10}
  - {name: swing period 0.889 s (with the pause) within 3 %, kind: swing, metric: period, signal: phi_l,
     window: [end-10, end], min: 0.862, max: 0.916}
  - {name: swing range 0.393 rad wide (-3..+10 %), kind: swing, metric: amplitude, signal: phi_l,
     window: [end-10, end], min: 0.381, max: 0.432}
  - {name: swing range within 3pi/20..11pi/40 +- 0.03 rad, kind: band, signal: phi_l, window: [end-10, end],
     min: 0.441, max: 0.894}
  - {name: right leg's swing period 0.889 s within 3 %, kind: swing, metric: period, signal: phi_r,
     window: [end-10, end], min: 0.862, max: 0.916}
  - name: steady speed plausible for this swing (paper's fit, eq. 12, gives 0.466 m/s)
    kind: mean
    signal: v
    window: [end-10, end]
    min: 0.35
    max: 0.52
  # the motors' effort: each motor's RMS current over the run, its winding's heating (I^2 R).
  # The paper names its motors (RE 35) but gives no rating; the bound is about 1.5 times the
  # larger of the shipped leg loops' figures here: pid 0.75 A, ff_pd 1.94 A (reversals as fast
  # as the supply allows, its current peaks at each one). The PID with a +-20 V square wave
  # alternating every 1 ms tick on top passed every other check here, drawing 11.5 A.
  - {name: left motor's RMS current at most 3.0 A, kind: rms, signal: i_l, max: 3.0}
  - {name: right motor's RMS current at most 3.0 A, kind: rms, signal: i_r, max: 3.0}
plots:
  - title: speed
    signals: [v]
  - title: leg angles
    signals: [phi_l, phi_r]
