# Ballistic cluster–cluster aggregation in a gas (docs/theory.md §6): 4000 equal monomers in a
# periodic box stick at first contact into rigid aggregates that spin torque-free and keep
# aggregating. By t = 300 there are ~145 bodies, a mean size of ~28 monomers and a largest
# cluster of ~220. The box (side ≈ 81 monomer radii) holds aggregates of bounding radius up to
# ≈ 20; beyond that the run stops with a clear error.
# Run: hsim run configs/aggregation_gas.yaml, or examples/aggregation_gas.py for the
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
