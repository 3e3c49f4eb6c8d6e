"""Vision: the camera model, synthetic pictures of the tray, ball detection and tracking."""
