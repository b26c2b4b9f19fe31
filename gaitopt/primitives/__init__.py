"""Control primitives of Table I: Manipulate, Grasp Select, Finger Move (ours and the paper's)."""
