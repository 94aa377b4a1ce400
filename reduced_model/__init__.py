"""reduced_model: the three-variable (θ, φ, α13) dynamics of a red blood cell in shear.

Keller–Skalak shape factors, potentials, right-hand sides, compiled integrators,
observables (rotation counting, return maps, regimes), searches and sweeps.
Dimensionless throughout (lengths by R0, energies by μR0², time by 1/γ̇ unless stated).
Knows nothing of meshes or files.
"""
