"""The simulated robot (pure: no rclpy). :mod:`.plant` is the project's own engine; later
engines go beside it, one module each."""
