"""Reference code the tests share: exact triangle-triangle tests (tri_tri), brute-force collision
references (collision_reference), collider meshes (collider_meshes), small simulations and finite
differences (simhelpers), and the command line in a subprocess (commands)."""
