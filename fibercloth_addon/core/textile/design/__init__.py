"""Cloth design (no bpy): the looks a cloth's yarns are made of and the weaver's colour
sequences that lay them out."""
