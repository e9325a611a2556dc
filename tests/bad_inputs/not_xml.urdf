This is a plain text file, not a URDF.
