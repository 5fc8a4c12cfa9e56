# Is it the law or the gains, behind the real loop? (docs/fair_comparison.md, "The cross-gain
# check on the real loop"): ffc and fbc both with one tuned design, on the fair comparison's 1000
# held-out arms behind its real loop (config/tuning/fair_real.yaml's uncertainty: the nominal
# model's error, 0-2 periods of delay, an encoder, noise; control at 2 ms over the 1 ms plant;
# seed 2026, 20 s). `ridc-sweep` runs it for fbc's seed-11 design; bench/cross_gains_real.py
# runs it for each seed's ffc and fbc designs (its `scenario`) and for the reference idc.
scenario: fair_real_best/seed11_384/fbc.yaml   # relative to this file
laws: [ffc, fbc]
samples: 1000
seed: 2026
duration: 20.0
batch_size: 250
failure_threshold: 0.1
set: {plant.dt: 0.002, controller.dt: 0.002, trajectory.dt: 0.002, plant.steps_per_command: 2,
      plant.sensor.velocity: difference}
parameters:
  plant.arm.m1: {dist: uniform, low: 0.8, high: 1.2, relative: true}
  plant.arm.m2: {dist: uniform, low: 0.8, high: 1.2, relative: true}
  plant.arm.r1: {dist: uniform, low: 0.8, high: 1.2, relative: true}
  plant.arm.r2: {dist: uniform, low: 0.8, high: 1.2, relative: true}
  controller.nominal.m1: {dist: uniform, low: 0.3, high: 1.3, relative_to: plant.arm.m1}
  controller.nominal.m2: {dist: uniform, low: 0.3, high: 1.3, relative_to: plant.arm.m2}
  controller.nominal.r1:
    dist: choice
    values: [1.0]
    relative_to: plant.arm.r1
  controller.nominal.r2:
    dist: choice
    values: [1.0]
    relative_to: plant.arm.r2
  plant.friction.coulomb: {dist: uniform, low: 0.25, high: 2.0, relative: true}
  plant.friction.viscous: {dist: uniform, low: 0.25, high: 2.0, relative: true}
  plant.disturbance.amplitude: {dist: uniform, low: 0.0, high: 2.0, relative: true}
  plant.initial.q: {dist: uniform, low: -4.0, high: 4.0, per_joint: true}
  plant.sensor.delay:
    dist: choice
    values: [0, 1, 2]
  plant.sensor.counts:
    dist: choice
    values: [16384, 65536, 262144]
  plant.sensor.position_noise: {dist: loguniform, low: 1.0e-06, high: 0.0001}
  plant.sensor.velocity_noise: {dist: loguniform, low: 0.0001, high: 0.01}
  plant.sensor.seed: {dist: integers, low: 1, high: 1000000}
