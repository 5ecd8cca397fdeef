// @ts-check
// The page's elements by id, each checked once to be the kind of element the code uses it as.

/**
 * The element with `id`, which must be a `type` (an `HTMLButtonElement`, say): a page whose markup no longer
 * matches the code fails here, by name, not later with an undefined property.
 *
 * @template {HTMLElement} T
 * @param {string} id
 * @param {{ new (): T }} type
 * @returns {T}
 */
export function byId(id, type) {
  const found = document.getElementById(id);
  if (!(found instanceof type)) throw new Error(`the page has no ${type.name} #${id}`);
  return found;
}

/**
 * The element with `id`, of any kind.
 *
 * @param {string} id
 * @returns {HTMLElement}
 */
export function $(id) {
  return byId(id, HTMLElement);
}

/**
 * Sets an element's text, unless it is that already: writing the same text still replaces the text node, which
 * costs a layout and a paint, and at the start of a run that repaint shares the cores with the worker.
 *
 * @param {HTMLElement} node
 * @param {string} text
 */
export function setText(node, text) {
  if (node.textContent !== text) node.textContent = text;
}
