"""Fibers as measured (no bpy): the fiber table, cross-section profiles, dyes and
their absorption, and spectra to RGB."""
