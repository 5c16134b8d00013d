"""Deep RL frontier selection (the paper's formulation first): state encoding, networks."""
