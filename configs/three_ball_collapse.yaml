# Three equal balls in 1D, the outer two converging on the middle one (docs/theory.md §3).
# With e = 0.5 > e_c = 7 - 4√3 ≈ 0.0718 there are finitely many collisions: no collapse.
# examples/three_ball_collapse.py runs it across e and bisects e_c.
name: three-ball collapse
dimension: 1
engine: fast
box: {kind: open}
particles:
  position: [[0.0], [2.0], [4.3]]
  velocity: [[0.9], [-0.1], [-0.8]]
  radius: 0.5
  mass: 1.0
collisions: {model: restitution, e: 0.5}
run: {until: 10.0}
