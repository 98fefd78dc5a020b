"""An identifier on scaled inputs and outputs, for the seed experiments outside the vessel layer."""

from __future__ import annotations

from vesselfmu.surrogates.dynamics import Scaler


class ScaledModel:
    """Inputs scaled as the identifier prefers ("standard" unless it says otherwise), outputs
    standardised; ``fit`` early-stops on ``validation`` (inputs, outputs)."""

    def __init__(self, identifier):
        self.identifier = identifier

    def fit(self, x, y, validation):
        self.x_scaler = Scaler(getattr(self.identifier, "preferred_scaling", "standard")).fit(x)
        self.y_scaler = Scaler().fit(y)
        self.identifier.fit(self.x_scaler.transform(x), self.y_scaler.transform(y),
                            validation=(self.x_scaler.transform(validation[0]),
                                        self.y_scaler.transform(validation[1])))
        return self

    def predict(self, x):
        return self.y_scaler.inverse(self.identifier.predict(self.x_scaler.transform(x)))
