"""ikplay viewer application: UI, rendering and window/headless hosts."""
