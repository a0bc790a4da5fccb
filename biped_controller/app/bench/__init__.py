"""``biped bench planner|loop|profile|recorder|replay|memory|engines``: commands that print
measured figures, one module each."""
