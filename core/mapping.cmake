# Mapping half of core (DESIGN §1–4): target_sources(oltsm_core PRIVATE ...)
