// Pointer drags that move the light instead of the camera. Listens in the capture phase, so a
// drag it takes is seen before OrbitControls' own pointerdown (which the owner disables for the
// duration via `start`).

export interface LightDragHandlers {
  // Whether this pointerdown starts a light drag (e.g. shift held).
  begins(e: PointerEvent): boolean;
  start(): void;
  // Motion since the last call in degrees: half the canvas width is 90.
  move(dxDeg: number, dyDeg: number): void;
  end(): void;
}

// Returns the function that removes the listeners.
export function listenForLightDrags(canvas: HTMLCanvasElement, handlers: LightDragHandlers): () => void {
  let drag: { x: number; y: number; pointerId: number } | null = null;
  const down = (e: PointerEvent) => {
    if (drag || !handlers.begins(e)) return;
    drag = { x: e.clientX, y: e.clientY, pointerId: e.pointerId };
    canvas.setPointerCapture(e.pointerId);
    e.preventDefault();
    handlers.start();
  };
  const move = (e: PointerEvent) => {
    if (!drag || e.pointerId !== drag.pointerId) return;
    const degPerPx = 180 / Math.max(1, canvas.clientWidth);
    const dx = (e.clientX - drag.x) * degPerPx;
    const dy = (e.clientY - drag.y) * degPerPx;
    drag.x = e.clientX;
    drag.y = e.clientY;
    handlers.move(dx, dy);
  };
  const up = (e: PointerEvent) => {
    if (!drag || e.pointerId !== drag.pointerId) return;
    drag = null;
    if (canvas.hasPointerCapture(e.pointerId)) canvas.releasePointerCapture(e.pointerId);
    handlers.end();
  };
  canvas.addEventListener('pointerdown', down, { capture: true });
  canvas.addEventListener('pointermove', move);
  canvas.addEventListener('pointerup', up);
  canvas.addEventListener('pointercancel', up);
  return () => {
    canvas.removeEventListener('pointerdown', down, { capture: true });
    canvas.removeEventListener('pointermove', move);
    canvas.removeEventListener('pointerup', up);
    canvas.removeEventListener('pointercancel', up);
  };
}
