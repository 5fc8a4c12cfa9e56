"""Command-line tools: ``ridc-sim`` (:mod:`.sim`, offline), ``ridc-experiment``
(:mod:`.experiment`, the node-suite launcher), ``ridc-analyze`` (:mod:`.analyze`, bags) and
``ridc-bench`` (:mod:`.bench`). Modules here may import rclpy where they talk to ROS."""
