"""Light in one fiber (no bpy): the Monte-Carlo tracer, baked BCSDF tables and
their cache, the Cycles closures fitted to them, and a fiber volume's phase."""
