"""``biped bench planner|loop|recorder|replay``: commands that print measured figures, one
module each."""
