"""The embedded procedural motion-language corpus (t2mlab's default data)."""
