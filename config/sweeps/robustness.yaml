# The README's robustness sweep: the study scenario's arm with every true parameter uncertain,
# the nominal model (controller.nominal.*) fixed at the study's belief.
scenario: study
laws: [ffc, fbc, afc, idc]
samples: 1000
seed: 2026
duration: 20.0
batch_size: 250
failure_threshold: 0.1          # rad^2: steady E_p above this on either joint = not tracking
parameters:
  plant.arm.m1: {dist: uniform, low: 0.8, high: 1.2, relative: true}      # true masses and lengths +-20 %
  plant.arm.m2: {dist: uniform, low: 0.8, high: 1.2, relative: true}
  plant.arm.r1: {dist: uniform, low: 0.8, high: 1.2, relative: true}
  plant.arm.r2: {dist: uniform, low: 0.8, high: 1.2, relative: true}
  plant.friction.coulomb: {dist: uniform, low: 0.25, high: 2.0, relative: true}   # friction x [0.25, 2]
  plant.friction.viscous: {dist: uniform, low: 0.25, high: 2.0, relative: true}
  plant.disturbance.amplitude: {dist: uniform, low: 0.0, high: 2.0, relative: true}  # payload x [0, 2]
  plant.initial.q: {dist: uniform, low: -4.0, high: 4.0, per_joint: true}       # start in [-4, 4]^2 rad
