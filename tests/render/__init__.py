"""Render tests: headless EGL (never skipped) and a real glfw window under Xvfb."""
