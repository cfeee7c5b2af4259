# Equilibrium elastic hard-sphere fluid, 1000 spheres at η = 0.3 (docs/theory.md §4):
# check the Enskog collision rate and the Carnahan–Starling pressure.
name: hard-sphere gas 3d
dimension: 3
box: {kind: periodic}
particles:
  generate: {kind: random_gas, n: 1000, packing_fraction: 0.3, temperature: 1.0, seed: 1}
  radius: 0.5
  mass: 1.0
collisions: {model: elastic}
run: {until: 20.0, seed: 1}
