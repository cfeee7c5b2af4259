# Freely cooling granular gas of 2000 disks (Haff's law, docs/theory.md §5).
# At φ = 0.2, T = 1 the Enskog rate per disk is ω0 = 2√π n σ g(σ) √(T/m) ≈ 1.29, and Haff's
# law (t0 = 2d / ((1 - e²) ω0) ≈ 16) gives ω0 t0 ln(1 + t/t0) ≈ 17 collisions per disk by t = 20.
# The box side (≈ 88.6, derived from n, radius and φ) is about 4 clustering lengths
# L_c ≈ 10 ℓ / √(1 - e²) ≈ 22 (ℓ ≈ 1): expect departures from Haff's law late in the run.
name: granular cooling 2d
dimension: 2
box: {kind: periodic}
particles:
  generate: {kind: random_gas, n: 2000, packing_fraction: 0.2, temperature: 1.0, seed: 1}
  radius: 0.5
  mass: 1.0
collisions: {model: restitution, e: 0.9}
run: {until: 20.0, seed: 1}
output: {path: out.h5, every: 0.5}
