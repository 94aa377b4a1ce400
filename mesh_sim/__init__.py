"""mesh_sim: a triangulated spectrin-network model of the red blood cell membrane.

Mesh generation, energy terms with analytic gradients, constrained minimization,
optical-tweezers stretching. Units: μm, pN, pN·μm (= 1e-18 J). Knows nothing of ODEs,
HDF5 or scenes.
"""
