"""drone-charger-marl: a drone and a mobile charger, a hybrid-action MARL benchmark."""
