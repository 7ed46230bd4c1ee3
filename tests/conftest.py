"""Project-wide pytest configuration."""

# the golden-image fixture shipped with ikplay (--update-goldens), and pytester for testing it
pytest_plugins = ["app.testing.pytest_plugin", "pytester"]
