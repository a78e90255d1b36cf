"""Built-in physics components, one module per slot. Each module is a plugin."""
