# Localization half of core (DESIGN §5): target_sources(oltsm_core PRIVATE ...)
