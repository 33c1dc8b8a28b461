"""Pure numpy/pinocchio algorithms: model, observer, controllers, admittance, plant. No rclpy."""
