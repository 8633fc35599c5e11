# Cross-process tests and the capture simulator
