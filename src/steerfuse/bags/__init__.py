"""Everything that touches ROS bags: message types, readers, the fast event decoder, writers."""
