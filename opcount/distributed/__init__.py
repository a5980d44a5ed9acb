"""Stage 5, distributed: messages between controllers, timing, load balancing."""
