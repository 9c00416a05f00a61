# wheelplan bench examples/experiment.yaml --out results
# Two robots, three planner configurations, the shipped lot: 3 problems x 2 seeds each (36 runs, under a minute).
name: lot-example
time_limit: 1            # s per run
runs: 2                  # seeds 0 and 1
maps:
  - file: parking_lot.yaml
    problems: 2          # random start/goal pairs, the same for every machine
  - file: parking_lot.yaml
    problems: [[[1.8, 8.0, 0.0], [15.85, 1.5, 1.5708]]]   # the README's parking manoeuvre
robots:
  - {name: car, model: reeds-shepp, turning_radius: 2.5, footprint: {type: box, length: 3.6, width: 1.6, rear: 0.7}}
  - {name: dd, model: diff-drive, v_max: 0.5, omega_max: 1.0, footprint: {type: circle, radius: 0.4}}
planners:
  - rrtconnect
  - {name: lattice-w1.5, planner: lattice, heuristic_weight: 1.5}
  - lattice
