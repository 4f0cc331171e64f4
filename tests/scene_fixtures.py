"""Helpers for the scene tests: a synthetic cut-out with marked neck and ankles."""
import numpy as np

from panotrack.pipeline.scenes.people import CutOut


def marker_cutout(neck=(20.5, 40.5), ankle=(20.5, 180.5), lean=0.0) -> CutOut:
    """A grey 'person' with a red 5x5 square centred on the neck and a blue one on the ankle midpoint."""
    img = np.zeros((200, 41, 4), np.uint8)
    img[10:195, 5:36] = (128, 128, 128, 255)
    for (a, b), colour in ((neck, (0, 0, 255)), (ankle, (255, 0, 0))):
        a, b = a + lean * (b - ankle[1]), b
        i, j = int(a - 2.5), int(b - 2.5)
        img[j : j + 5, i : i + 5] = (*colour, 255)
    neck_a = neck[0] + lean * (neck[1] - ankle[1])
    return CutOut("marker", img, (neck_a, neck[1]), (ankle[0] - 3, ankle[1]), (ankle[0] + 3, ankle[1]))
