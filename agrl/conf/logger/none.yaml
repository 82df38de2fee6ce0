# No metric stream (metrics.csv and the figures are still written).
backend: none
