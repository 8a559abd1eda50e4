"""Chase policies: scripted controllers and (later) learned ones. Imports cuav_env for constants only."""
