# About 1000 spheres settling under self-gravity into a bound rubble pile in contact
# (docs/theory.md §7). A cold ball at filling factor 0.3, e = 0.5, no merging;
# the resting contacts are regularised by the TC rule. The ball has radius 1.49, so its
# free-fall time is t_ff = sqrt(3π/(32 G ρ)) = 2.03 with G = 1 and total mass 1.
name: rubble pile
dimension: 3
box: {kind: open}
particles:
  generate: {kind: uniform_sphere, n: 1000, packing_fraction: 0.3, temperature: 0.0, seed: 2}
  radius: 0.1
  mass: 0.001
collisions: {model: restitution, e: 0.5}
collapse: {action: tc, tc: 1.0e-4}
gravity: {G: 1.0, method: tree, theta: 0.5, dt: 0.005}
run: {until: 20.0}
output: {path: rubble_pile.h5, every: 0.5}
