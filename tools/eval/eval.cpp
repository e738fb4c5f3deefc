namespace occwm::eval {}
