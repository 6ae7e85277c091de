# A physical attack pattern: its family, its search-space vector, and the lines it draws.
string family          # single_line | double_line | two_lines | n_lines | empty
string geometry        # adversedrive | centred ('' = centred: patterns made before geometries)
float64[] parameters   # the family's parameter vector, in the family's own units
LineSegment[] lines
