namespace occwm::render {}
