# A cold uniform cloud of 2000 spheres collapsing under self-gravity (docs/theory.md §7).
# Filling factor 0.05, cloud radius 1.03, total mass 1, G = 1: free-fall time
# t_ff = sqrt(3π/(32 G ρ)) = 1.15. Collisions are exact during each drift; e = 0.5, and the TC
# rule (Luding & McNamara 1998) keeps the dense core from an inelastic collapse.
name: cold collapse
dimension: 3
box: {kind: open}
particles:
  generate: {kind: uniform_sphere, n: 2000, packing_fraction: 0.05, temperature: 0.0, seed: 1}
  radius: 0.03
  mass: 0.0005
collisions: {model: restitution, e: 0.5}
collapse: {action: tc, tc: 1.0e-4}
gravity: {G: 1.0, method: tree, theta: 0.5, dt: 0.01}
run: {until: 1.15}
output: {path: cold_collapse.h5, every: 0.05}
