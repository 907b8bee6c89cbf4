from hypothesis import HealthCheck, settings

# derandomize: each property test draws the same examples on every run, so CI and a
# developer see the same result (a failure reproduces; a pass is not luck of the draw)
settings.register_profile("derrt", deadline=None, max_examples=30, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("derrt")
