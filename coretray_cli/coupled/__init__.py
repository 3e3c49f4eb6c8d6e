"""The coupled walker: the ball rolls in its tray on the walker (model, tilt motor)."""
