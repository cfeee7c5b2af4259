# Ballistic cluster–cluster aggregation in a gas (issue 7 item 3; REFERENCE.md §6): 4000 equal
# monomers in a periodic box stick at first contact into rigid aggregates that spin torque-free
# and keep aggregating. By t = 300 there are ~165 bodies, a mean size of ~24 monomers and a
# largest cluster of ~270 (a few seconds of wall time). The box (side ≈ 81 monomer radii) holds
# aggregates of bounding radius up to ≈ 20; beyond that the run stops with a clear error.
# Run: hsim run configs/aggregation_gas.yaml, or scripts/aggregation_gas.py for the
# cluster-size distribution over time.
name: aggregation gas
dimension: 3
box: {kind: periodic}
particles:
  generate: {kind: random_gas, n: 4000, packing_fraction: 0.004, temperature: 1.0, seed: 1}
  radius: 0.5
  mass: 1.0
collisions: {model: stick}
run: {until: 300.0, seed: 1}
