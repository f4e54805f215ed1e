# Localization tests: target_sources(oltsm_core_tests PRIVATE ...)
